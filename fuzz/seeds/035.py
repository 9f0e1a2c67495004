from sdf import *

f = box(1.5) - sphere(1)

f.save('out.stl')
