from sdf import *

# Define the first torus
torus1 = torus(1, 0.25)

# Define the second torus
torus2 = torus(1, 0.25).translate((0, 0, 2))

# Combine the two tori in a chain
chain = torus1 | torus2

chain.save('out.stl')
