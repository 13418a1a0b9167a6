"""Mesh builders: the fingertip O-grid, fingertip sections imported from mesh files, the bubble
membrane loops and structured blocks for verification."""
