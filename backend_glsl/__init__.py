"""The GLSL backend: a variant's DAG as a float32 fragment shader (Shadertoy, GLSL 3.30,
GLSL ES 3.00 / WebGL2), and running it on OpenGL (docs/backend_glsl.md)."""
