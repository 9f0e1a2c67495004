from sdf import *

f = sphere() | sphere((2, 0, 0)) | sphere((0, 2, 0))

f.save('out.stl')
