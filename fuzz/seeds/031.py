from sdf import *

# Create a main sphere
main_sphere = sphere()

# Create the text
FONT = 'ArialRegular.ttf'
TEXT = 'Hello, world!'

text_sdf = text(FONT, TEXT).extrude(0.1).orient(Y).wrap_around(-10, 10) # Adjust the wrap around values based on the size of the text

# Combine the main sphere and text
result = main_sphere | text_sdf

result.save('out.stl')
