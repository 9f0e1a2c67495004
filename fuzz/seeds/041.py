from sdf import *

f = sphere(1) - box(0.5)
f.save('out.stl')
