from sdf import *

f1 = sphere()
f2 = text('ArialRegular.ttf', 'Skoltech').extrude(0.1).translate((0, 0, -1))

final_mesh = f1 | f2
final_mesh.save('out.stl')
