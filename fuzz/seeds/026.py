from sdf import *

# Define the basic building block shape for the chain ring
ring = torus(0.5, 0.1)

# Create the chain by repeating the ring shape along the Z-axis
chain = ring.repeat(10, (0, 0, 1))

# Save the chain as an STL file
chain.save('out.stl')
