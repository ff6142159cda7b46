/* SFEM and metrics declarations (being written) */
