"""sph: smoothed-particle hydrodynamics for brittle solids (Benz & Asphaug 1994, 1995, 1999)."""
