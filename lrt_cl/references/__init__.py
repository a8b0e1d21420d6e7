"""The reference densities: the quadrature, the Monte Carlo reference and the store on disk.
(lrt_cl.reference, the public function, is references.methods.reference.)"""
