from sdf import *

f = box(1)
f.save('out.stl')
