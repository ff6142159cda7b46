/* SFEM and metrics implementation (being written) */
