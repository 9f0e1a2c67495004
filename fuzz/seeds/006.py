from sdf import *

f = sphere() & sphere((1, 1, 0)) & sphere((1, -1, 0))

f.save('out.stl')
