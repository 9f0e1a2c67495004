from sdf import *

f = sphere(1)
for i in range(1, 10):
    f |= sphere(1 + i)

f.save('out.stl')
