/* output declarations: PNG, colormap, SVG, VTK (being written) */
