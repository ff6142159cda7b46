static void suite_output(void) {}
