from sdf import *

f = box(1)
f = f.rotate(20 * pi / 180, Z)
f.save('out.stl')
