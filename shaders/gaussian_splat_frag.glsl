/* The Gaussian's falloff over its quad, as the core's renderer blends it (alpha capped at 0.99,
 * fragments under 1/255 dropped), premultiplied for back-to-front "over" blending. */

void main()
{
  float power = -0.5 * (conic.x * offset.x * offset.x + 2.0 * conic.y * offset.x * offset.y +
                        conic.z * offset.y * offset.y);
  float alpha = min(0.99, colour.a * exp(power));
  if (alpha < 1.0 / 255.0) {
    discard;
  }
  FragColor = vec4(colour.rgb * alpha, alpha);
}
