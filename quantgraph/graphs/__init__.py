"""The graphs room: QuantGraph on weighted DAGs (``dag``: path encodings, the local and global stages)."""
