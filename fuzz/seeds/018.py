from sdf import *

# Define the text and font
FONT = 'ArialRegular.ttf'
TEXT = 'Who are you?'

# Measure the text dimensions
w, h = measure_text(FONT, TEXT)

# Create the text mesh and extrude it
f = text(FONT, TEXT).extrude(0.1)

# Save the mesh to 'out.stl'
f.save('out.stl')
