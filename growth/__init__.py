"""One growth step of the rudiments (docs/model.md sections 3 and 4).

- density: chondrocyte density Cd(xi) along each rudiment, a P1 field.
- law: growth rates eps_b, eps_m and strain eps_g per node; biological share.
- eigenstrain: the growth displacement of the free bodies for eps_g.
- warp: move the mesh by it; mean-ratio quality and the remesh decision.
- realign: put the grown rudiments back in their loading place.
- step: the growth of one sub-step, from the rates to the grown, realigned mesh.
"""
