/* pattern statistics (being written) */
