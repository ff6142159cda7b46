/* output implementation (being written) */
