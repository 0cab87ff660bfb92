"""World data: the terrain image, the material table, the moving-pixel store, the pixel
ledger, the fixed clock and the procedural world generator."""
