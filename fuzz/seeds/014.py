from sdf import *

cube = box(1)
sphere = sphere(0.75, (1.5, 0, 0))
text = text('ArialRegular.ttf', 'Skoltech').extrude(0.1).translate((0.5, -1, 0))
result = cube | sphere | text
result.save('out.stl')
