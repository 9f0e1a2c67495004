from sdf import *

f = sphere(1) - box(1.5)

f.save('out.stl')
