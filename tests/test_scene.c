static void suite_scene(void) {}
