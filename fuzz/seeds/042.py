from sdf import *

f = rounded_box((1, 1, 1, 1), 0.1)

f.save('out.stl')
