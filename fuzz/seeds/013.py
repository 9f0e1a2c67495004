from sdf import *

cube = box(1)
sphere = sphere(0.75, (1.5, 0, 0))
result = cube | sphere
result.save('out.stl')
