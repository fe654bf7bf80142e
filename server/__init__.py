"""mock3d: documents that look 3D and relight, built from 2D shape maps."""
