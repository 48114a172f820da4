"""The cutting algorithm of Sifakis, Der and Fedkiw (2007) on top of :mod:`cutfem.geometry`."""
