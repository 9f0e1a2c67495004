from sdf import *

f = sphere()
f.save('out.stl')
