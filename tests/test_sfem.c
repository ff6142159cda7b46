static void suite_sfem(void) {}
