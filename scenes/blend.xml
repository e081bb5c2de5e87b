<!-- blendbsdf: diffuse and glass mixed 0.3 (weight 0 = first child), diffuse and gold by a bitmap weight, and a floor of diffuse and plastic weighted by a checkerboard's inverted scalar value. -->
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
        <bsdf type="blendbsdf">
            <texture type="checkerboard" name="weight">
                <transform name="to_uv"><scale value="5"/></transform>
                <float name="color0" value="0.9"/>
                <float name="color1" value="0.15"/>
            </texture>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.2, 0.15"/></bsdf>
            <bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.1, 0.3, 0.7"/></bsdf>
        </bsdf>
    </shape>
    <shape type="rectangle" id="wall">
        <transform name="to_world"><scale x="3" y="2"/><translate y="1.2" z="-1.5"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.55"/></bsdf>
    </shape>
    <shape type="sphere" id="glassy">
        <point name="center" x="-0.7" y="0.5" z="0"/>
        <float name="radius" value="0.5"/>
        <bsdf type="blendbsdf">
            <float name="weight" value="0.3"/>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.7, 0.3"/></bsdf>
            <bsdf type="dielectric"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="gilded">
        <point name="center" x="0.75" y="0.5" z="0.2"/>
        <float name="radius" value="0.5"/>
        <bsdf type="blendbsdf">
            <texture type="bitmap" name="weight">
                <string name="filename" value="textures/tiles.png"/>
            </texture>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.3, 0.8"/></bsdf>
            <bsdf type="conductor">
                <rgb name="eta" value="0.143, 0.375, 1.442"/>
                <rgb name="k" value="3.983, 2.386, 1.603"/>
            </bsdf>
        </bsdf>
    </shape>
</scene>
