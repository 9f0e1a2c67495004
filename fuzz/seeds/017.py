from sdf import *

# Define the body of the dog
body = sphere(1.5) & box((1.5, 1, 2)).translate((0, 0, -0.5))

# Define the head of the dog
head = sphere(1) & box((1, 0.8, 1)).translate((0, 0.5, 1))

# Define the legs of the dog
leg = capsule(-Y, Y, 0.3).rotate(pi / 4, X)
legs = leg.translate((-0.5, -1.5, -1)) | leg.translate((0.5, -1.5, -1))

# Combine all parts of the dog
dog = body | head | legs

# Save the 3D mesh to 'out.stl'
dog.save('out.stl')
