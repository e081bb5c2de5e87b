<!-- Smooth plastic: default polypropylene over a red base, a nonlinear one with a checkerboard base and tinted coat, twosided plastic on a textured floor. -->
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
            <lookat origin="0, 1.6, 4.5" target="0, 0.6, 0" up="0, 1, 0"/>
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
        <point name="position" x="1.5" y="3" z="2"/>
        <rgb name="intensity" value="14, 13, 12"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="-2" y="2.5" z="0.5"/>
        <rgb name="intensity" value="5, 6, 8"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.15, 0.18, 0.22"/>
    </emitter>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="twosided">
            <bsdf type="plastic">
                <texture type="bitmap" name="diffuse_reflectance">
                    <string name="filename" value="textures/tiles.png"/>
                    <transform name="to_uv"><scale value="3"/></transform>
                </texture>
                <float name="int_ior" value="1.6"/>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="rectangle" id="wall">
        <transform name="to_world"><scale x="3" y="2"/><translate y="1.2" z="-1.5"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.55"/></bsdf>
    </shape>
    <shape type="sphere" id="red-plastic">
        <point name="center" x="-0.7" y="0.5" z="0"/>
        <float name="radius" value="0.5"/>
        <bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.8, 0.1, 0.1"/></bsdf>
    </shape>
    <shape type="sphere" id="nonlinear-plastic">
        <point name="center" x="0.75" y="0.5" z="0.2"/>
        <float name="radius" value="0.5"/>
        <bsdf type="plastic">
            <texture type="checkerboard" name="diffuse_reflectance">
                <rgb name="color0" value="0.95, 0.9, 0.3"/>
                <rgb name="color1" value="0.1, 0.3, 0.8"/>
                <transform name="to_uv"><scale x="6" y="3"/></transform>
            </texture>
            <rgb name="specular_reflectance" value="0.9, 0.8, 1.0"/>
            <boolean name="nonlinear" value="true"/>
            <string name="int_ior" value="acrylic glass"/>
        </bsdf>
    </shape>
</scene>
