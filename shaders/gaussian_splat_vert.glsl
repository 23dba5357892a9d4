/* One quad per Gaussian, its corners along the axes of the Gaussian's screen-space (EWA)
 * footprint, as far as its falloff reaches 1/255. Declarations come from the create-info in
 * addon/drape_blender/viewport.py: corner, slot; view_projection, viewport_size,
 * texture_width; the samplers gaussians (4 texels per Gaussian: mean and opacity, covariance
 * xx xy xz yy, covariance yz zz, colour) and order (the Gaussian drawn in each slot, back to
 * front, sorted by the core each redraw). */

vec4 texel(sampler2D image, int index)
{
  return texelFetch(image, ivec2(index % texture_width, index / texture_width), 0);
}

void main()
{
  int id = int(texel(order, int(slot)).r);
  vec4 mean_opacity = texel(gaussians, 4 * id);
  vec4 c0 = texel(gaussians, 4 * id + 1);
  vec4 c1 = texel(gaussians, 4 * id + 2);
  vec4 clip = view_projection * vec4(mean_opacity.xyz, 1.0);
  if (clip.w <= 1e-4) { /* behind the eye: outside the clip volume */
    gl_Position = vec4(0.0, 0.0, 2.0, 1.0);
    return;
  }
  mat3 cov = mat3(c0.x, c0.y, c0.z, c0.y, c0.w, c1.x, c0.z, c1.x, c1.y);
  /* Jacobian of the pixel position (y up) by the world point, for any projection:
   * pixel = (row . p / w + 1) size / 2 with w = row3 . p, rows of view_projection. */
  vec3 row0 = vec3(view_projection[0][0], view_projection[1][0], view_projection[2][0]);
  vec3 row1 = vec3(view_projection[0][1], view_projection[1][1], view_projection[2][1]);
  vec3 row3 = vec3(view_projection[0][3], view_projection[1][3], view_projection[2][3]);
  vec3 jx = 0.5 * viewport_size.x * (row0 * clip.w - clip.x * row3) / (clip.w * clip.w);
  vec3 jy = 0.5 * viewport_size.y * (row1 * clip.w - clip.y * row3) / (clip.w * clip.w);
  /* The renderer's 0.3 pixel dilation keeps sub-pixel Gaussians visible. */
  float a = dot(jx, cov * jx) + 0.3;
  float b = dot(jx, cov * jy);
  float c = dot(jy, cov * jy) + 0.3;
  float det = a * c - b * b;
  float mid = 0.5 * (a + c);
  float spread = sqrt(max(mid * mid - det, 0.0));
  float major = mid + spread, minor = max(mid - spread, 0.1);
  vec2 axis = abs(b) > 1e-8 ? normalize(vec2(b, major - a)) : (a >= c ? vec2(1.0, 0.0) : vec2(0.0, 1.0));
  /* Out to where the falloff drops below the fragment cut of 1/255 (3.33 sigma at opacity 1). */
  float reach = sqrt(2.0 * log(max(255.0 * mean_opacity.w, 1.0)));
  offset = reach * (corner.x * sqrt(major) * axis + corner.y * sqrt(minor) * vec2(-axis.y, axis.x));
  conic = vec3(c, -b, a) / det;
  colour = vec4(texel(gaussians, 4 * id + 3).rgb, mean_opacity.w);
  gl_Position = clip + vec4(offset * 2.0 / viewport_size * clip.w, 0.0, 0.0);
}
