from sdf import *

f = box(1)
f = f.scale(5)
f.save('out.stl')
