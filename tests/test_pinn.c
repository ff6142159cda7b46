static void suite_pinn(void) {}
