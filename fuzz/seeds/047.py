from sdf import *

FONT = 'ArialRegular.ttf'
TEXT = 'Skoltech'

# Measure text dimensions
w, h = measure_text(FONT, TEXT)

# Create cube
cube = box((2, 1, 1))

# Create text and extrude
text_sdf = text(FONT, TEXT).extrude(0.2)

# Translate text to be centered on cube face
text_sdf = text_sdf.translate((-w/2, -h/2, 0))

# Difference operation to cut text out of cube
result = cube - text_sdf

# Save result to 'out.stl'
result.save('out.stl')
