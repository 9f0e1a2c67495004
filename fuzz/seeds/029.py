from sdf import *

FONT = 'ArialRegular.ttf'
TEXT = 'Skoltech'

w, h = measure_text(FONT, TEXT)

f = text(FONT, TEXT).extrude(0.1)

f.save('out.stl')
