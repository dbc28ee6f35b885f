"""Pictures: the paper's figures, paths, atlas and boundary figures, and the explorer page."""
