from sdf import *

cube = box(1)
cube.save('out.stl')
