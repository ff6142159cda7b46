static void suite_stability(void) {}
