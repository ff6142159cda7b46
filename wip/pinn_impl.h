/* PINN (being written) */
