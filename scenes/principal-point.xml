<!-- A perspective camera whose image plane is shifted (principal_point_offset_x/y, as the mitsuba-blender exporter writes on every camera), with its fov along y: a row of spheres and stripes on a floor, shifted right and down by fractions of the film; box filter. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="360"/>
    <default name="height" value="240"/>
    <default name="max_depth" value="3"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="40"/>
        <string name="fov_axis" value="y"/>
        <float name="principal_point_offset_x" value="0.17"/>
        <float name="principal_point_offset_y" value="-0.11"/>
        <transform name="to_world">
            <lookat origin="0.5, 1.2, 5" target="0, 0, 0" up="0, 1, 0"/>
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
    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.85, 0.85, 0.8"/></bsdf>
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.8, 0.15, 0.1"/></bsdf>
    <bsdf type="diffuse" id="blue"><rgb name="reflectance" value="0.1, 0.2, 0.8"/></bsdf>
    <shape type="rectangle" id="floor">   <!-- y = -1, normal +y -->
        <transform name="to_world"><matrix value="5 0 0 0   0 0 1 -1   0 -5 0 0   0 0 0 1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="stripe_left">
        <transform name="to_world"><matrix value="0.25 0 0 -1.6   0 1.5 0 0.5   0 0 1 -1.5   0 0 0 1"/></transform>
        <ref id="red"/>
    </shape>
    <shape type="rectangle" id="stripe_right">
        <transform name="to_world"><matrix value="0.25 0 0 1.6   0 1.5 0 0.5   0 0 1 -1.5   0 0 0 1"/></transform>
        <ref id="blue"/>
    </shape>
    <shape type="sphere" id="left_sphere">
        <point name="center" x="-0.9" y="-0.5" z="0.3"/>
        <float name="radius" value="0.5"/>
        <ref id="white"/>
    </shape>
    <shape type="sphere" id="mirror_sphere">
        <point name="center" x="0.5" y="-0.4" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="conductor"/>
    </shape>
    <emitter type="point">
        <point name="position" x="1.5" y="3" z="3"/>
        <rgb name="intensity" value="25, 25, 25"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.05, 0.07, 0.1"/>
    </emitter>
</scene>
