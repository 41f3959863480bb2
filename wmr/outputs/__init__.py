"""Where results go: output directories, file names, the run report, and the
signals that must not cut a write in half."""
