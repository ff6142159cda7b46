static void suite_geometry(void) {}
