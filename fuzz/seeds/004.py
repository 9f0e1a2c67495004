from sdf import *

sphere_radius = 0.3

f1 = sphere(0.5)
f2 = text('ArialRegular.ttf', 'Skoltech').extrude(0.1).translate((0, 0, -1))
f3 = sphere(sphere_radius).translate((-0.5, 0, 0))
f4 = sphere(sphere_radius).translate((0.5, 0, 0))
f5 = sphere(sphere_radius).translate((0, 0.5, 0))

final_mesh = f1 | f2 | f3 | f4 | f5
final_mesh.save('out.stl')
