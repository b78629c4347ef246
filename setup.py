"""Build script: the metadata is in setup.cfg; this adds the one compiled kernel.

``meshrecon.dvs._dipole_kernels`` (direct dipole sums, see ``meshrecon/dipoles.py``) is
optional: where no C compiler is available the build skips it and meshrecon falls back
to NumPy and FMM3D for the quadrature occupancies.
"""

import sys

from setuptools import Extension, setup

compile_args, link_args = [], []
if sys.platform.startswith("linux"):
    # -fno-math-errno lets sqrt vectorise; -fopenmp-simd honours the loops' "omp simd"
    # pragmas without the OpenMP runtime (the threads are plain pthreads: fork-safe).
    compile_args = ["-O3", "-fno-math-errno", "-fopenmp-simd", "-pthread"]
    link_args = ["-pthread"]
elif sys.platform == "darwin":
    compile_args = ["-O3", "-fno-math-errno", "-pthread"]
elif sys.platform == "win32":
    compile_args = ["/O2"]

setup(
    ext_modules=[
        Extension(
            "meshrecon.dvs._dipole_kernels",
            sources=["meshrecon/dvs/_dipole_kernels.c"],
            depends=["meshrecon/dvs/_dipole_simd.h", "meshrecon/dvs/_dipole_tree.h", "meshrecon/dvs/_dipole_far.h"],
            extra_compile_args=compile_args,
            extra_link_args=link_args,
            optional=True,
        )
    ]
)
