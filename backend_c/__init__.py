"""C backend: emit C from a DAG, build it with gcc, load it with ctypes (issue 4).

It may import shd_lang; shd_lang never imports it.
"""
