<!-- Mesh attributes as textures: a PLY sheet's float vertex colours as a diffuse reflectance, blended by a 1-component face attribute with a conductor tinted by a face colour; a second copy shaded by a 1-component vertex attribute, broadcast and scaled. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 3.2, 3.0" target="0, 0, 0.1" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <emitter type="point">
        <point name="position" x="0.5" y="3" z="1.5"/>
        <rgb name="intensity" value="12, 12, 12"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.3, 0.35, 0.45"/>
    </emitter>

    <shape type="ply" id="blended-sheet">
        <string name="filename" value="meshes/attributes.ply"/>
        <transform name="to_world"><translate x="-1.05"/></transform>
        <bsdf type="blendbsdf">
            <texture type="mesh_attribute" name="weight">
                <string name="name" value="face_gloss"/>
            </texture>
            <bsdf type="diffuse">
                <texture type="mesh_attribute" name="reflectance">
                    <string name="name" value="vertex_color"/>
                </texture>
            </bsdf>
            <bsdf type="conductor">
                <texture type="mesh_attribute" name="specular_reflectance">
                    <string name="name" value="face_shade_color"/>
                    <float name="scale" value="0.9"/>
                </texture>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="ply" id="grey-sheet">
        <string name="filename" value="meshes/attributes.ply"/>
        <transform name="to_world"><rotate y="1" angle="90"/><scale value="0.8"/><translate x="1.1"/></transform>
        <bsdf type="diffuse">
            <texture type="mesh_attribute" name="reflectance">
                <string name="name" value="vertex_w"/>
                <float name="scale" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
</scene>
