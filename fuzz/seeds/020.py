from sdf import *

torus1 = torus(1.5, 0.25)
torus2 = torus(1, 0.25)

chain = torus1 | torus2.translate((0, 0, 0.5))
chain.save('out.stl')
