from sdf import *

f = sphere() - box(1)

f.save('out.stl')
