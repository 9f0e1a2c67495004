from sdf import *

sphere = sphere(0.5, (1.5, 0, 0))
text = text('ArialRegular.ttf', 'Skoltech').extrude(0.1).translate((0.5, -1, 0)).rotate(pi/2, Y)
result = sphere | text
result.save('out.stl')
