"""Looking at runs: the 3-D replay (viser) and its robot meshes."""
