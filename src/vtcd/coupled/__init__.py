"""The coupled vehicle-slab-track solver (paper eq. 9).

``system`` holds the coupled equations (NumPy reference), ``kernels`` the compiled step that
must reproduce it, ``integrators`` Zhai's explicit scheme and its stability limit, ``results``
the recorder that turns the step outputs into a Dataset, and ``simulation`` the build-once,
run-many driver with the cyclic track window.
"""
