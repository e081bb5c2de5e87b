<!-- Bump maps (a raw 8-bit grey height PNG): a diffuse floor (a mesh: dp/du, dp/dv from its uvs, to_uv tiling and a scale), a mirror and a diffuse sphere (the sphere's dp/du, dp/dv), each shaded about the normal the height gradient gives, lit by point lights. -->
<scene version="3.0.0">
    <default name="spp" value="4"/>
    <default name="width" value="160"/>
    <default name="height" value="120"/>
    <default name="max_depth" value="4"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0.4, 1.8, 3.6" target="0, 0.4, 0" up="0, 1, 0"/>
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
        <point name="position" x="1.5" y="2.6" z="1.8"/>
        <rgb name="intensity" value="12, 11, 10"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="-2" y="1.2" z="0.8"/>
        <rgb name="intensity" value="3, 4, 6"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.15, 0.18, 0.22"/>
    </emitter>

    <texture type="bitmap" id="heights">
        <string name="filename" value="textures/heights.png"/>
        <boolean name="raw" value="true"/>
    </texture>

    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="2.5"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="bumpmap">
            <float name="scale" value="0.6"/>
            <texture type="bitmap" name="height">
                <string name="filename" value="textures/heights.png"/>
                <boolean name="raw" value="true"/>
                <transform name="to_uv"><scale x="3" y="2"/></transform>
            </texture>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.55, 0.5"/></bsdf>
        </bsdf>
    </shape>
    <shape type="sphere" id="mirror-sphere">
        <point name="center" x="-0.6" y="0.5" z="0"/>
        <float name="radius" value="0.5"/>
        <bsdf type="bumpmap">
            <float name="scale" value="0.5"/>
            <ref id="heights"/>
            <bsdf type="conductor"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="diffuse-sphere">
        <transform name="to_world">
            <scale value="0.45"/><rotate x="0.6" y="0.8" angle="70"/><translate x="0.6" y="0.45" z="0.3"/>
        </transform>
        <bsdf type="bumpmap">
            <float name="scale" value="1"/>
            <ref id="heights"/>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.5, 0.7"/></bsdf>
        </bsdf>
    </shape>
</scene>
