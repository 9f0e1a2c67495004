from sdf import *

# Create a cube with side length 1
cube = box(1)

# Create text 'Skoltech' and extrude it
FONT = 'ArialRegular.ttf'
TEXT = 'Skoltech'
text_mesh = text(FONT, TEXT).extrude(0.1)

# Translate the text mesh to be on top of the cube
text_mesh = text_mesh.translate((0, 0, 1.1))

# Take the difference between the cube and the text mesh
result_mesh = cube - text_mesh

# Save the resulting mesh to 'out.stl' file
result_mesh.save('out.stl')
