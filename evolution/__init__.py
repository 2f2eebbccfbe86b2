"""evolution: collisional cascade of asteroid size distributions using the qdstar laws."""
