<!-- Materials of instances.xml, included as a scene: its children join the including scene. -->
<scene version="3.0.0">
    <bsdf type="diffuse" id="matte_orange"><rgb name="reflectance" value="0.85, 0.45, 0.15"/></bsdf>
    <bsdf type="dielectric" id="glass"><float name="int_ior" value="1.5"/><float name="ext_ior" value="1.0"/></bsdf>
    <include filename="floor.xml"/>
</scene>
