"""Reading and writing: bags, motion-capture files, tables and atomic outputs."""
